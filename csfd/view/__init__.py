"""`csfd view`: the team live (or a match's logs replayed) over the Foxglove WebSocket
protocol (docs/view.md).

* `scene`: pure, records (robots, balls, ground truth) -> the scene's entities;
* `foxglove_scene`: those entities as a `foxglove.SceneUpdate` (and the timestamp and pose
  of every Foxglove message of ours, the game log's too);
* `state`: what the viewer knows of the team, fed by teamnet messages and truth lines;
* `server`: the foxglove-sdk server and the view's channels;
* `live`: teamnet (as the read-only `observer`) and the world's truth socket -> the server;
* `replay`: a match's MCAP logs, merged by time, -> the same server.
"""
