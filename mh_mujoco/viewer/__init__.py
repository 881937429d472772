"""The viser web viewer of rollout files (depends on `mh_mujoco.record`, never on a live env).

- `meshes`: MjModel geoms -> vertex/face arrays.
- `scene`: `RolloutScene`, the nodes of one rollout, posed frame by frame.
- `app`: `ViewerApp` (the server and its GUI) and `serve`, behind `mh-mujoco view`.
- `export`: `export_html`, behind `mh-mujoco view ROLLOUT --export FILE.html`.
"""
