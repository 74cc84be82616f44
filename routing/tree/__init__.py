"""The YAML tree language (docs/trees.md): safe loading, skill registry, validation,
py_trees construction, runner, BT.CPP XML export and the ``routing`` tree commands.

Main entry points: :func:`routing.tree.loader.load_tree`, :class:`routing.tree.registry.Skill`
with :func:`routing.tree.registry.register_skill`, :func:`routing.tree.runner.run_tree`,
:func:`routing.tree.xml_export.to_xml`.
"""
