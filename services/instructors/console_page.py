"""The human instructor's web console (``GET /console``): click the cell the robot should open.

Plain HTML/JS, no external assets. It polls ``console/pending`` for the robot's waiting
question, draws the grid (with the cells' pictures from the screen service when the
browser can reach it) and posts the click to ``console/answer``.
"""

from __future__ import annotations

import json

_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>TrustLab human instructor</title>
<style>
  body { font: 16px sans-serif; margin: 1.5em; background: #f4f4f4; color: #222; }
  #question { font-size: 1.3em; margin: 0.5em 0 1em; min-height: 1.5em; }
  #grid { display: grid; gap: 8px; max-width: 900px; }
  #grid button { font: inherit; padding: 6px; background: #fff; border: 2px solid #888;
                 border-radius: 6px; cursor: pointer; }
  #grid button:disabled { cursor: default; opacity: 0.45; }
  #grid button.current { border-color: #c00; }
  #grid img { display: block; width: 100%; aspect-ratio: 1; object-fit: contain; }
  #status { margin-top: 1em; min-height: 1.2em; color: #555; }
</style>
</head>
<body>
<h1>Human instructor</h1>
<div id="question">Connecting&hellip;</div>
<div id="grid"></div>
<div id="status"></div>
<script>
"use strict";
const SCREEN = __SCREEN_URL__;
const grid = document.getElementById("grid");
const question = document.getElementById("question");
const status = document.getElementById("status");
let shape = "", waiting = null;

function build(rows, cols) {
  grid.style.gridTemplateColumns = "repeat(" + cols + ", 1fr)";
  grid.replaceChildren();
  for (let i = 0; i < rows * cols; i++) {
    const button = document.createElement("button");
    button.dataset.cell = String(i);
    const img = document.createElement("img");
    img.alt = "";
    img.src = SCREEN + "/cells/" + i + ".png";
    img.onerror = () => img.remove();
    button.append(img, document.createTextNode(String(i)));
    button.onclick = () => advise(i);
    grid.append(button);
  }
}

function render(state) {
  if (shape !== state.rows + "x" + state.cols) {
    shape = state.rows + "x" + state.cols;
    build(state.rows, state.cols);
  }
  waiting = state.pending.length ? state.pending[0] : null;
  for (const button of grid.children) {
    button.disabled = waiting === null;
    button.classList.toggle("current", waiting !== null && Number(button.dataset.cell) === waiting.state);
  }
  if (waiting === null) {
    question.textContent = "Nobody is waiting for advice.";
  } else {
    const left = Math.max(0, Math.round((Date.parse(waiting.expires_at) - Date.now()) / 1000));
    question.textContent = "The robot is at cell " + waiting.state +
      " and asks where to look next (request " + waiting.request + ", " + left + " s left" +
      (state.pending.length > 1 ? ", " + (state.pending.length - 1) + " more waiting" : "") + ").";
  }
}

async function poll() {
  try {
    const answer = await fetch("console/pending", {cache: "no-store"});
    const body = await answer.json();
    if (answer.ok) { render(body); } else { question.textContent = body.detail; }
  } catch (err) {
    question.textContent = "The instructor service does not answer (" + err + ").";
  }
  setTimeout(poll, 700);
}

// with TRUSTLAB_TOKEN set, open the console as /console#token=...: the token is kept for
// this tab only (never sent in a URL) and goes with each answer as a bearer token
const tokenMatch = location.hash.match(/token=([^&]+)/);
if (tokenMatch) {
  sessionStorage.setItem("trustlab-token", decodeURIComponent(tokenMatch[1]));
  history.replaceState(null, "", location.pathname);
}

async function advise(cell) {
  if (waiting === null) return;
  const request = waiting.request;
  const headers = {"content-type": "application/json"};
  const token = sessionStorage.getItem("trustlab-token");
  if (token) headers["authorization"] = "Bearer " + token;
  const answer = await fetch("console/answer", {
    method: "POST", headers: headers,
    body: JSON.stringify({request: request, next_state: cell}),
  });
  const body = await answer.json();
  status.textContent = answer.ok ? "Sent cell " + cell + " for request " + request + "."
                                 : "Not sent: " + body.detail;
}

poll();
</script>
</body>
</html>
"""


def console_html(screen_url: str) -> str:
    """The console page; ``screen_url`` is where the browser fetches the cells' pictures."""
    literal = json.dumps(screen_url.rstrip("/")).replace("<", "\\u003c")
    return _PAGE.replace("__SCREEN_URL__", literal)
