"""Several aircraft, one search: the frames and plans they share (docs/team.md)."""
