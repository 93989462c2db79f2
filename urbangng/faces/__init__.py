"""The faces a planner meets: the command line, case files and their runner, the report, the batch runner.

They compose the stages through the registry of planning uses
(:mod:`urbangng.analyses`) and keep no parameter list and no default of their own.
"""
