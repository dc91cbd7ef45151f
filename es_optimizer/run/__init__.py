"""The science of one run, without middleware: its configuration and protocol, seeds, the
evolution's generation cycle and pipeline, post-evaluation, the work a generation describes,
and the records it produces. :mod:`es_optimizer.run.local` is the whole loop in one process;
the optimizer node drives the same code through :mod:`es_optimizer.dispatch`."""
