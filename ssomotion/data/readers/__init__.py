"""Readers of motion-capture and motion-dataset files (BVH, DeepMimic, AMASS, BABEL, HUMANISE).

Each reader parses one file format into plain arrays or small dataclasses; conversion to the
project's SMPL-X motion vector lives in :mod:`ssomotion.data.retarget` (skeletal sources) or
in the reader itself (SMPL-X sources). Every problem with a file is raised as
:class:`~ssomotion.errors.InputFileError` naming the file.
"""
