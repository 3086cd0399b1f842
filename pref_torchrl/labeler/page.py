"""The labeler's single page (HTML + a little JavaScript, no build step, no external files).

The page carries its run's token (:func:`page`) and sends it with every request: the server
takes answers only from a page it served (see :class:`~pref_torchrl.labeler.LabelServer`).
"""
from __future__ import annotations

import string

__all__ = ["PAGE", "page"]

_URL_SAFE = set(string.ascii_letters + string.digits + "-_")

PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>pref_torchrl labeler</title>
<style>
 body { font-family: system-ui, sans-serif; margin: 24px; color: #222; }
 h1 { font-size: 20px; margin: 0 0 4px; }
 #progress { color: #555; margin-bottom: 16px; }
 .pair { display: flex; gap: 24px; }
 .seg { border: 2px solid #ccc; border-radius: 8px; padding: 8px; text-align: center; }
 .seg img { width: 300px; display: block; }
 .buttons { margin: 16px 0; display: flex; gap: 12px; }
 button { font-size: 16px; padding: 8px 18px; border-radius: 6px; border: 1px solid #888; background: #f4f4f4;
          cursor: pointer; }
 button:disabled { opacity: 0.4; cursor: default; }
 #status { min-height: 1.4em; color: #0a6; }
 #status.error { color: #b00; }
 table { border-collapse: collapse; margin-top: 8px; }
 td { padding: 2px 12px 2px 0; }
 kbd { border: 1px solid #aaa; border-radius: 3px; padding: 0 4px; font-size: 12px; }
</style></head>
<body>
<h1>Which segment is better?</h1>
<div id="progress">waiting for the first query...</div>
<div class="pair">
  <div class="seg"><img id="left-img" alt="left segment"><div>left <kbd>&larr;</kbd> <kbd>a</kbd></div></div>
  <div class="seg"><img id="right-img" alt="right segment"><div>right <kbd>&rarr;</kbd> <kbd>d</kbd></div></div>
</div>
<div class="buttons">
  <button id="left" data-choice="left">left is better</button>
  <button id="right" data-choice="right">right is better</button>
  <button id="equal" data-choice="equal">equal <kbd>e</kbd></button>
  <button id="skip" data-choice="skip">skip <kbd>s</kbd></button>
</div>
<div id="status"></div>
<table id="counters"></table>
<script>
const TOKEN = "{{TOKEN}}";  // this run's token: the server takes answers only with it
const AUTH = {"X-Labeler-Token": TOKEN};
let current = null;
const $ = (id) => document.getElementById(id);
function setButtons(on) { for (const b of document.querySelectorAll("button")) b.disabled = !on; }
async function poll() {
  try {
    const r = await fetch("/api/query", {cache: "no-store", headers: AUTH});
    const s = await r.json();
    const budget = s.budget ? " / " + s.budget : "";
    $("progress").textContent = "answered " + s.answered + budget
      + (s.query ? " \u00b7 query " + s.query.query : " \u00b7 waiting for the next query...");
    $("counters").innerHTML = Object.entries(s.counters).map(([k, v]) =>
      "<tr><td>" + k + "</td><td>" + (Number.isInteger(v) ? v : v.toFixed(2)) + "</td></tr>").join("");
    if (s.query && (!current || current.query !== s.query.query)) {
      current = s.query;
      $("left-img").src = s.query.media[0] + "?token=" + encodeURIComponent(TOKEN);
      $("right-img").src = s.query.media[1] + "?token=" + encodeURIComponent(TOKEN);
      document.body.dataset.query = String(current.query);
      setButtons(true);
    } else if (!s.query) { current = null; delete document.body.dataset.query; setButtons(false); }
  } catch (e) { $("status").textContent = "labeler not reachable: " + e; $("status").className = "error"; }
}
function showError(text) { $("status").textContent = text; $("status").className = "error"; }
async function answer(choice) {
  if (!current) return;
  const q = current.query;
  setButtons(false);
  let r, body;
  try {
    r = await fetch("/api/answer", {method: "POST", headers: {"Content-Type": "application/json", ...AUTH},
                                    body: JSON.stringify({query: q, choice: choice})});
    body = await r.json().catch(() => ({error: "the labeler answered " + r.status + " without a reason"}));
  } catch (e) {  // the labeler is down: nothing was saved, the query is still open here
    showError("query " + q + " was not sent, the labeler is not reachable (" + e + "); answer again when it is");
    setButtons(true);
    return;
  }
  if (r.ok) {
    $("status").textContent = "saved query " + q + ": " + choice; $("status").className = ""; current = null;
  } else {
    // not saved (a full disk: 500, a page of an earlier start: 403): say why; the query stays open
    showError(body.error);
    if (current && current.query === q) setButtons(true);
  }
  poll();
}
for (const b of document.querySelectorAll("button")) b.addEventListener("click", () => answer(b.dataset.choice));
document.addEventListener("keydown", (e) => {
  const key = {ArrowLeft: "left", a: "left", ArrowRight: "right", d: "right", e: "equal", s: "skip"}[e.key];
  if (key) { e.preventDefault(); answer(key); }
});
setButtons(false);
poll();
setInterval(poll, 400);
</script>
</body></html>
"""


def page(token: str) -> str:
    """The page with ``token`` (``secrets.token_urlsafe``: letters, digits, ``-`` and ``_``) in its script."""
    if not token or not set(token) <= _URL_SAFE:
        raise ValueError(f"token={token!r} is not allowed: URL-safe letters, digits, '-' and '_' only")
    return PAGE.replace("{{TOKEN}}", token)
