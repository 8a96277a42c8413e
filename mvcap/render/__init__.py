"""mvcap.render"""
