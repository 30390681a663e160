"""The browser viewer (viser): live episodes, replays of run folders, HTML exports.

data (run folder -> Snapshot), scene (Snapshot -> node arrays, no viser), geometry
(ellipses, occupancy fields, colours), hud (risk plot, metrics), app (viser nodes,
the replay GUI, the export), live (the episode's on_step hook), cli (ducct-view),
browser / shots (headless-Chromium screenshots). See docs/viewer.md.
"""
