"""The swarm in a browser: the replay page of a record (`swarm replay`) and the live view of a
running world (`swarm view`). Both are one page (assets/page.html) with the same script
(assets/core.js draws, assets/app.js plays), fed by a different source: the run inlined in the
page (assets/replay.js) or the viewer's event stream (assets/live.js)."""
