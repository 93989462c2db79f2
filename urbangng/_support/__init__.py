"""What every stage leans on: parameter checks and feedback, resource limits, safe files, signals, the cluster.

Nothing here knows a mesh, a node or a planning use; every other folder may import it.
"""
