"""Game logs: every daemon and the match world write MCAP files of their game, `csfd report`
reads them back (docs/logs.md: the channels, their schemas, rotation and failure handling).

    channels.py   the channels: topics, JSON Schemas, Foxglove's well-known schemas
    records.py    a robot's cycle record and the world's state as channel messages
    writer.py     rotating MCAP files written with the `mcap` package (one thread)
    recorder.py   the daemon's and the world's recorder: a bounded queue to the writer thread
    reader.py     the logs of one or several matches read back, merged by time
    report.py     the paper's table 1, formation, localization and ball error, match figures
"""
