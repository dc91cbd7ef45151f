"""Cart-pole tasks: the long double pole of the paper (``cartpole/LongDoublePole``)."""
