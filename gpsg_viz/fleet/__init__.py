"""Many logs at once: every (log, configuration) scored on a Dask cluster, merged into one table.

sources (where the logs are) -> plan (tasks, and what an earlier run already did) ->
engine (Dask or in-process) running task (one log, one configuration) -> merge (the
table, the per-log documents) and worst (recordings of the worst outages); run ties
them together for the `gpsg-viz fleet` command. Tasks carry paths or URLs, never logs:
each worker reads its own file.
"""
