// Injected by tests/aggregation.rs into a copy of the report: what a person sees, laid out by
// the browser, written as JSON into <pre id="probe"> (read back with --dump-dom): every id and
// the repeated ones, every link, every <use> or clip path that does not resolve inside its own
// <svg>, every element that overflows the page, its parent or its own box, and where Fig 4(a)'s
// inset and Fig 4 lie on the page (CSS px).
(function () {
  var out = { ids: [], duplicate_ids: [], links: [], broken_fragments: [], overflow: [], width: 0, height: 0, inset: null, figure: null };
  var seen = {};
  document.querySelectorAll('[id]').forEach(function (e) {
    if (e.id === 'probe') return;
    out.ids.push(e.id);
    if (seen[e.id]) out.duplicate_ids.push(e.id); else seen[e.id] = 1;
  });
  document.querySelectorAll('a[href], img[src], link[href], script[src]').forEach(function (e) {
    out.links.push(e.getAttribute('href') || e.getAttribute('src'));
  });
  document.querySelectorAll('use').forEach(function (u) {
    var h = u.getAttribute('href') || u.getAttributeNS('http://www.w3.org/1999/xlink', 'href');
    var svg = u.closest('svg');
    var t = h && h[0] === '#' ? document.getElementById(h.slice(1)) : null;
    if (!t || t.closest('svg') !== svg) out.broken_fragments.push(h);
  });
  document.querySelectorAll('[clip-path]').forEach(function (g) {
    var m = /url\(#([^)]+)\)/.exec(g.getAttribute('clip-path'));
    var t = m ? document.getElementById(m[1]) : null;
    if (!t || t.closest('svg') !== g.closest('svg')) out.broken_fragments.push(g.getAttribute('clip-path'));
  });
  var vw = document.documentElement.clientWidth;
  out.width = vw;
  out.height = document.documentElement.scrollHeight;
  document.querySelectorAll('body *').forEach(function (e) {
    if (e.closest('svg') && e.tagName.toLowerCase() !== 'svg') return;
    var r = e.getBoundingClientRect();
    var parent = e.parentElement.getBoundingClientRect();
    var name = e.tagName.toLowerCase() + (e.id ? '#' + e.id : '');
    if (r.right > vw + 0.5 || r.left < -0.5) out.overflow.push(name + ' beyond the page: ' + r.left + '..' + r.right);
    else if (e.scrollWidth > e.clientWidth + 1 && getComputedStyle(e).overflowX === 'visible' && e.clientWidth > 0)
      out.overflow.push(name + ' content wider than its box: ' + e.scrollWidth + ' > ' + e.clientWidth);
    else if (r.right > parent.right + 0.5 && e.parentElement !== document.body.parentElement)
      out.overflow.push(name + ' wider than its parent ' + e.parentElement.tagName.toLowerCase() + ': ' + r.right + ' > ' + parent.right);
  });
  var box = function (e) { if (!e) return null; var r = e.getBoundingClientRect(); return [r.left + scrollX, r.top + scrollY, r.width, r.height]; };
  out.inset = box(document.querySelector('#figure-4 rect.inset'));
  out.figure = box(document.querySelector('#figure-4 svg'));
  var pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
})();
