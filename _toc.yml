# Table of contents. A chapter enters here when it has content.
format: jb-book
root: book/intro
parts:
  - caption: About this book
    chapters:
      - file: book/status
  - caption: "The simulated drive"
    chapters:
      - file: book/hardware/simulated_drive
  - caption: "Kinney, de Callafon, de Oliveira: spectral over-bounding"
    chapters:
      - file: book/kinney/overbound
  - caption: "Bagherieh and Horowitz: data-driven mixed H2/H∞ design"
    chapters:
      - file: book/bagherieh/datadriven
  - caption: "Chen and Tomizuka: reduced-complexity Youla parameterisation"
    chapters:
      - file: book/chen/youla
      - file: book/chen/youla_bands
      - file: book/chen/youla_repetitive
  - caption: "Your own drive"
    chapters:
      - file: book/own_drive/own_drive
  - caption: "Capstone: from a production lot to a shipped controller"
    chapters:
      - file: book/capstone/capstone
  # Further chapters go here, in this order: book/own_drive/... after the papers, then
  # book/capstone/...; the appendices, the API reference and the references stay last.
  - caption: Appendix
    chapters:
      - file: book/appendix/numerical_notes
  - caption: API reference
    chapters:
      - file: book/api/index
        sections:
          - file: book/api/frequency
          - file: book/api/hardware
          - file: book/api/overbound
          - file: book/api/datadriven
          - file: book/api/youla
          - file: book/api/reduction
          - file: book/api/validation
          - file: book/api/io
          - file: book/api/capstone
          - file: book/api/experiments
  - caption: References
    chapters:
      - file: book/bibliography
