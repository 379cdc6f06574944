"""The kiosk page (``GET /``): the monitor, full-screen, in a browser before the robot.

It shows the grid, then each opened cell, as the service's server-sent events
(``GET /events``) say, without reloading. Self-contained (no external assets), so it
works on a monitor with no internet. The ``<body>`` carries ``data-cell`` and
``data-frame`` (what the last event said) and ``data-shown`` (the frame whose picture
has finished loading), so a test or a person can see where the page is.
"""

KIOSK_HTML = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>TrustLab screen</title>
<style>
  html, body { margin: 0; height: 100%; background: #000; overflow: hidden; }
  #screen { display: block; width: 100vw; height: 100vh; object-fit: contain; }
  body:not([data-cell="grid"]) #screen { image-rendering: pixelated; }
  #status { position: fixed; right: 8px; bottom: 6px; font: 14px sans-serif; color: #bbb;
            display: none; }
  body[data-connected="no"] #status { display: block; }
</style>
</head>
<body data-cell="grid" data-frame="" data-shown="" data-connected="no">
<img id="screen" src="scene.png" alt="the monitor">
<div id="status">reconnecting&hellip;</div>
<script>
"use strict";
const screen = document.getElementById("screen");
const body = document.body;
function show(state) {
  const cell = state.cell === null ? "grid" : String(state.cell);
  body.dataset.cell = cell;
  body.dataset.frame = String(state.frame);
  screen.onload = () => { body.dataset.shown = String(state.frame); };
  screen.src = cell === "grid" ? "scene.png" : "cells/" + cell + ".png";
}
const events = new EventSource("events");
events.addEventListener("frame", (e) => show(JSON.parse(e.data)));
events.onopen = () => { body.dataset.connected = "yes"; };
events.onerror = () => { body.dataset.connected = "no"; };
</script>
</body>
</html>
"""
