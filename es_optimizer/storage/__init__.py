"""A run on disk: ``runs/<run_id>/`` with its configuration, checkpoint, best policy and the
outbox of generations the recorder has not confirmed, all written atomically and in order on
a thread of their own so that a killed run resumes exactly."""
