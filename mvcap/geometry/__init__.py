"""mvcap.geometry"""
