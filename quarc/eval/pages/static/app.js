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
            var keep = stepperState(el);
            el.innerHTML = html;
            el.dataset.last = html;
            el.dataset.updates = String(+(el.dataset.updates || 0) + 1);
            el.querySelectorAll(".stepper").forEach(function (s) { stepper(s, keep); });
          }
          if (live) { setTimeout(tick, every); } else { el.dataset.settled = "1"; }
        });
      }).catch(function () { setTimeout(tick, every * 2); });
    }
    setTimeout(tick, every);
  }
  // The episode stepper: one frame at a time, the step's skill, feedback and effect beside it;
  // the slider, the buttons and the keys <- -> move it. A live episode follows its newest step
  // until the reader moves back.
  function stepperState(el) {
    var s = el.querySelector(".stepper");
    if (!s || !s._show) { return null; }
    return {at: s._at, follow: s.dataset.follow === "1"};
  }
  function stepper(root, keep) {
    var frames = [].slice.call(root.querySelectorAll("[data-frame]"));
    var slider = root.querySelector("#step-slider"), label = root.querySelector("#step-label");
    var n = frames.length;
    if (!n) { return; }
    function show(i, byHand) {
      i = Math.max(1, Math.min(n, i));
      frames.forEach(function (f) { f.hidden = +f.dataset.frame !== i; });
      slider.value = String(i);
      root._at = i;
      root.dataset.current = String(i);
      if (byHand) { root.dataset.follow = i === n && root.dataset.follow === "1" ? "1" : "0"; }
      var h = frames[i - 1].querySelector("h3");
      label.textContent = "frame " + i + " of " + n + (h ? ": " + h.textContent : "");
    }
    root._show = show;
    var start = +slider.value || 1;
    if (keep && !keep.follow && keep.at) { root.dataset.follow = "0"; start = keep.at; }
    else if (root.dataset.follow === "1") { start = n; }
    show(start, false);
    slider.addEventListener("input", function () { show(+slider.value, true); });
    root.querySelector("#step-prev").addEventListener("click", function () { show(root._at - 1, true); });
    root.querySelector("#step-next").addEventListener("click", function () { show(root._at + 1, true); });
  }
  document.querySelectorAll(".stepper").forEach(function (s) { stepper(s, null); });
  document.addEventListener("keydown", function (e) {
    var t = e.target, s = document.querySelector(".stepper");
    if (!s || !s._show || e.altKey || e.ctrlKey || e.metaKey) { return; }
    if (t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA")) { return; }
    if (e.key === "ArrowLeft") { s._show(s._at - 1, true); e.preventDefault(); }
    if (e.key === "ArrowRight") { s._show(s._at + 1, true); e.preventDefault(); }
  });
  // Compare: each side offers only the planners of the run chosen on that side.
  var pick = document.getElementById("pick");
  if (pick && pick.dataset.planners) {
    var offered = JSON.parse(pick.dataset.planners);
    pick.querySelectorAll("select[data-side]").forEach(function (runSel) {
      runSel.addEventListener("change", function () {
        var ps = pick.querySelector('select[name="p' + runSel.dataset.side + '"]'), old = ps.value;
        ps.innerHTML = "";
        (offered[runSel.value] || []).forEach(function (p) {
          var o = document.createElement("option"); o.value = p; o.textContent = p; o.selected = p === old; ps.appendChild(o);
        });
      });
    });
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
