# The Foxglove view of an episode (`scoop view` beside the nodes, or
# `scoop bench loop --view` in process): a Foxglove WebSocket server and
# one MCAP file per episode. Open docs/foxglove_layout.json in Foxglove.
view:
  host: 127.0.0.1   # localhost only; 0.0.0.0 exposes the view to the network
  port: 8765        # Foxglove's default; 0 picks a free port (printed)
  tip_hz: 20.0      # scoop tip poses and /tf forwarded at most this often
  # Work the view's thread may hold before it drops some (it never makes
  # the loop wait; it runs on idle CPU time only): an attempt queues about
  # ten jobs, and its execution one per tip pose (~200 at 20 Hz).
  queue: 1024
