"""Training of the localizer's learned part, the CRNN sign-text recognizer (seed §2.3.1).

:mod:`localizer.training.crnn_model` (the torch network and its ONNX export) and
:mod:`localizer.training.crnn_train` (batches, augmentation, the CTC training loop,
validation) need torch, the ``train`` extra; nothing else in the localizer imports torch
(inference runs the exported ONNX model, :mod:`localizer.perception.crnn`).
:mod:`localizer.training.crnn_eval` and :mod:`localizer.training.detector_crops` do not.
This package imports none of them.
"""
