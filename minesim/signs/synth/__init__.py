"""The synthetic sign-image dataset generator (``minesim signs``): labelled frames of the
simulator's own roadways for training and testing plate detectors and text recognizers.

* :mod:`~minesim.signs.synth.generate` — the frame loop and the output folder;
* :mod:`~minesim.signs.synth.params` — every range and rate of the generator;
* :mod:`~minesim.signs.synth.world` — the routes and sign texts of each split;
* :mod:`~minesim.signs.synth.views` — camera viewpoints and lighting per frame;
* :mod:`~minesim.signs.synth.augment` — image nuisances (dust, dirt, blur, noise, JPEG);
* :mod:`~minesim.signs.synth.labels` — corners, visibility and readability of each plate;
* :mod:`~minesim.signs.synth.text_crops` — rectified-crop look-alikes of plate textures,
  for training recognizers.
"""
