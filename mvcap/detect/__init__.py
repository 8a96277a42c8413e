"""mvcap.detect"""
