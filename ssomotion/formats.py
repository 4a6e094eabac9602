"""Names of the scene formats the loaders and commands accept (light: no heavy imports)."""

#: ``--format`` choices: ``auto`` picks by file name / layout; ``sso`` reads an occupancy.
SCENE_FORMATS = ("auto", "prox", "prox-e", "replica", "mesh", "sso")
