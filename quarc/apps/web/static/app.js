// Live parts of a page: an element with data-live="URL" fetches URL every data-every ms
// (default 1500) and takes its HTML while the server answers X-Quarc-Live: 1; it stops when the
// server says 0 (the run or episode is over). No reload: the rest of the page stays as it is.
(function () {
  function poll(el) {
    var every = +(el.dataset.every || 1500);
    function tick() {
      if (document.body.dataset.sending) { return; }  // a choice is on its way: its answer replaces the page
      fetch(el.dataset.live, {cache: "no-store", headers: {"X-Quarc-Part": "1"}}).then(function (r) {
        var live = r.headers.get("X-Quarc-Live") === "1";
        return r.text().then(function (html) {
          if (r.ok && html !== el.dataset.last) {
            el.innerHTML = html;
            el.dataset.last = html;
            el.dataset.updates = String(+(el.dataset.updates || 0) + 1);
          }
          if (live) { setTimeout(tick, every); } else { el.dataset.settled = "1"; }
        });
      }).catch(function () { setTimeout(tick, every * 2); });
    }
    setTimeout(tick, every);
  }
  document.querySelectorAll("[data-live]").forEach(poll);
  // Buttons of a form are disabled once one is pressed, so that a choice is sent once.
  document.querySelectorAll("form.once").forEach(function (f) {
    f.addEventListener("submit", function (e) {
      var b = e.submitter;
      if (b && b.name) { var h = document.createElement("input"); h.type = "hidden"; h.name = b.name; h.value = b.value; f.appendChild(h); }
      f.querySelectorAll("button").forEach(function (x) { x.disabled = true; });
      document.body.dataset.sending = "1";
    });
  });
  window.addEventListener("load", function () {
    var im = [].slice.call(document.images);
    document.body.dataset.imagesTotal = im.length;
    document.body.dataset.imagesLoaded = im.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  });
})();
