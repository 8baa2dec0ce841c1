"""Pictures: training curves, t-SNE of skills, trajectory maps, experiment charts.

- ``curves``: every stage's training curves of a run (``slhsp plot curves``);
- ``tsne``: skill-prior and skill-posterior samples embedded by t-SNE (Figure 5);
- ``trajectory``: the agent's own episodes traced and drawn (Figure 6);
- ``charts``: grouped bars and curves against the annotation fraction (tables, Figure 4);
- ``files``: atomic PNG writing.
"""
