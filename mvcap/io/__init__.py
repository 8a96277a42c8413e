"""mvcap.io"""
