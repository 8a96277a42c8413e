"""mvcap.body"""
