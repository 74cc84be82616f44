"""Behaviour-tree leaves (py_trees behaviours). They use only routing.backend.Backend."""
