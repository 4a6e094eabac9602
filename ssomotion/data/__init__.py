"""Motion data: readers (AMASS, BABEL, HUMANISE, BVH, DeepMimic), retargeting onto the body
model, synthetic motions, training windows, scene pairing, the corpora and their dataset.

The main entry points: :func:`ssomotion.data.corpus.build_corpus` (``ssomotion data build``)
and :class:`ssomotion.data.dataset.MotionCorpus`.
"""
