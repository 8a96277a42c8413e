"""mvcap.training: the estimator's training and validation workflows (above the estimator, render and eval).

- :mod:`~mvcap.training.train`: the YAML-configured training loop (single process or torchrun /
  DistributedDataParallel); ``mvcap train`` is its front.
- :mod:`~mvcap.training.validation`: scores weights on held-out synthetic data (``mvcap validate``).
- :mod:`~mvcap.training.rendered`: rendered person crops for the rgb mode.
"""
