"""mvcap.eval"""
