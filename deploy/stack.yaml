# The stack: one process per service, started and supervised by `benchtalk stack up`, and the
# same services in compose.yaml (generated from this file: `benchtalk stack compose`).
# {endpoint}, {scene}, {out}, {record} (the recording's path, {out}/recording.mcap unless
# the demo names one per dialogue) and {state} (the folder of what survives a restart,
# {out}/state: reasoning.json, motion.json, sim.json) are filled in by the launcher.
# `container:` is for compose.yaml only: more arguments, and ports published on the host's
# 127.0.0.1 only.
router:
  listen: "{endpoint}"
  container:
    ports: [7447]
services:
  recorder:
    args: [--out, "{record}", --scene, "{scene}"]
  asr:
    args: [--scene, "{scene}"]
  language:
    args: [--scene, "{scene}"]
  spatial:
    args: [--scene, "{scene}"]
  sim:
    args: [--scene, "{scene}", --state, "{state}"]
  motion:
    args: [--scene, "{scene}", --rapid-out, "{out}/rapid", --state, "{state}"]
  viz:
    args: [--save, "{out}/view.rrd"]
    container:
      args: [--serve, --bind, 0.0.0.0]   # the web viewer (page 9090, stream 9876)
      ports: [9090, 9876]
  reasoning:
    args: [--scene, "{scene}", --state, "{state}"]
  tts:
    args: [--out, "{out}/tts"]
