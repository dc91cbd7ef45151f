"""es_evaluators: evaluator nodes that wrap each simulator family, and the controller node
that runs an evolved policy on a robot."""
