// Records on <body> what a browser made of the page: images found and loaded, script and resource errors (with
// what failed). The site check (docs/check_site.py) reads these attributes from headless Chromium's DOM.
(function () {
  var errors = [];
  window.addEventListener('error', function (e) {
    var what = e.message || (e.target && (e.target.src || e.target.href)) || 'unknown';
    errors.push(String(what).slice(0, 200));
  }, true);
  window.addEventListener('load', function () {
    var imgs = Array.prototype.slice.call(document.images);
    var body = document.body;
    body.setAttribute('data-images', imgs.length);
    body.setAttribute('data-images-loaded', imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length);
    body.setAttribute('data-script-errors', errors.length);
    body.setAttribute('data-script-error-list', errors.join(' | '));
  });
})();
