"""mvcap.fit"""
