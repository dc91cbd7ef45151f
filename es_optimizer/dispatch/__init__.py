"""Handing a run's generations to evaluators and admitting what comes back, without
middleware: the run driver the optimizer node calls, the generation in progress, leases,
answers to re-sent requests, rate limits and the roster of live evaluators. Every input here is
untrusted and is checked against the state it claims."""
