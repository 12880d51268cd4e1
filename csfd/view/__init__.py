"""`csfd view`: the team live (or a match's logs replayed) over the Foxglove WebSocket
protocol (docs/view.md).

* `scene`: pure, records (robots, balls, ground truth) -> the scene's entities -> a
  `foxglove.SceneUpdate`;
* `state`: what the viewer knows of the team, fed by teamnet messages and truth lines;
* `server`: the foxglove-sdk server and the view's channels;
* `live`: teamnet (as the read-only `observer`) and the world's truth socket -> the server;
* `replay`: a match's MCAP logs, merged by time, -> the same server.
"""
