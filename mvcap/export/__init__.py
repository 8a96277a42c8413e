"""mvcap.export"""
