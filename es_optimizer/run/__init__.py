"""The ROS-free core of a run: configuration, seeds, leases, per-generation bookkeeping,
post-evaluation and checkpoints. The optimizer node only moves messages in and out of it, and
the single-process benchmark drives the very same code without any middleware."""
