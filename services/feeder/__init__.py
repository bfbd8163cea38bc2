"""The feeder: a conveyor that delivers (issue 19). Parts drawn from a seeded list are put at
the end of a conveyor band at a set rate, through the sim's scene edits, so the cell runs as a
palletising station; a part that arrived is in the scene for the next utterance.

In: a feed file (config.py), the scene (SCENE_GET). Out: SceneEdit requests (SCENE_EDIT).
Rules kept: the same file gives the same parts in the same order; a part is put down only
where the sim accepts it: while the end of the band is taken, the next part waits (it is
asked again at the next tick) and nothing is lost; a part refused for any other reason is
skipped with a log line. The clock (the rate) is the node's; the core has none.
"""
