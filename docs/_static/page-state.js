// Records on <body> what a browser made of the page: images found and loaded, script errors. The site check
// (docs/check_site.py) reads these attributes from headless Chromium's DOM.
(function () {
  var errors = 0;
  window.addEventListener('error', function () { errors += 1; }, true);
  window.addEventListener('load', function () {
    var imgs = Array.prototype.slice.call(document.images);
    var body = document.body;
    body.setAttribute('data-images', imgs.length);
    body.setAttribute('data-images-loaded', imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length);
    body.setAttribute('data-script-errors', errors);
  });
})();
