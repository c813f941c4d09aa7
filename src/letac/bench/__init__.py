"""Performance benchmarks (L4), one module per ``letac bench <area> --json`` command, each
returning one JSON-ready dict: ``sim`` (renderer frames/s, episode real-time factor), ``render``
(the renderer's benchmark contacts and frames/s), ``tactile`` (perception latency and accuracy),
``qp`` (DAQP vs OSQP at equal accuracy), ``controller`` (the control tick of every controller),
``mpc_layer`` (our layer vs qpth), ``encoder`` (runtime encoder vs eager, training step),
``collect`` (process pool vs serial) and ``wsg50`` (the client's loopback round trip and stream).

Nothing in the production packages imports this one; the torch work of the learned model's
benchmarks is :mod:`letac.learning.workloads` (torch only in ``letac.learning``).
"""
