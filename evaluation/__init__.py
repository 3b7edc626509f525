"""The comparison harness behind ``auvctl compare`` (``auvctl.evaluation``).

Not implemented yet: see the harness issue (build step 3 of 7).
"""
