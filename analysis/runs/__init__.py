"""The study machinery: samples, outcomes, executors, sandboxes and the journal."""
