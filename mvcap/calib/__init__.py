"""mvcap.calib"""
