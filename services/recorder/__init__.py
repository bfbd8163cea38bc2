"""The `recorder` service: every message on the bus into one MCAP file.

Inputs: every key under benchtalk/** of its cell (subscribed raw; recorded under the logical
key, so a recording replays into any cell), or with `--all-cells` of every cell (recorded
under the wire key, benchtalk/<cell>/... outside the default cell). Output: an MCAP file (shared.recording:
topic = key expression, jsonschema schemas, json encoding, log time = the message's stamp).
Rules: a frame is written only if it decodes as its key's type (bad frames are logged and
counted by the bus layer, not recorded); the file is finished cleanly on SIGTERM/SIGINT.
"""
