"""The paper's evaluation (L4): its experiments as suites of seeded trials, run on a process pool
or Ray with resume, their metrics and the report (``letac evaluate``, ``letac demo``)."""
