# Table of contents. A chapter enters here when it has content.
format: jb-book
root: book/intro
parts:
  - caption: About this book
    chapters:
      - file: book/status
  - caption: References
    chapters:
      - file: book/bibliography
