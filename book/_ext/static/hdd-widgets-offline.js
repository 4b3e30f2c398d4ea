/* hddlib book: run the ipywidgets 8 HTML manager from the build, with MathJax 3 (issue 12).
 *
 * 1. The manager's stylesheet asks for its Font Awesome files at a URL derived from the require.js
 *    module path "@jupyter-widgets/html-manager/dist/...", which by default resolves next to the
 *    page (404 on every page). Map that module path to the copy in _static/html-manager/.
 * 2. The manager typesets widget descriptions with MathJax 2's `MathJax.Hub.Queue`; the book
 *    loads MathJax 3, where that call throws. Give it a small Hub that calls MathJax 3.
 */
(function () {
  var here = document.currentScript ? document.currentScript.src : document.baseURI;
  var dist = new URL("html-manager", here).href;
  if (window.require && window.require.config) {
    window.require.config({ paths: { "@jupyter-widgets/html-manager/dist": dist } });
  }
  function shim() {
    var MJ = window.MathJax;
    if (!MJ || MJ.Hub || typeof MJ.typesetPromise !== "function") return;
    MJ.Hub = {
      Queue: function (cmd) {
        var el = cmd && cmd[2];
        var ready = MJ.startup && MJ.startup.promise ? MJ.startup.promise : Promise.resolve();
        ready.then(function () { return MJ.typesetPromise(el ? [el] : undefined); })
             .catch(function (e) { console.warn("MathJax typeset of a widget label failed", e); });
      }
    };
  }
  // MathJax is loaded with `defer`: it has replaced window.MathJax before DOMContentLoaded, and this
  // listener is registered before the widget manager's.
  document.addEventListener("DOMContentLoaded", shim);
})();
