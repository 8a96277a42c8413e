"""mvcap.estimator"""
