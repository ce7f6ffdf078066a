"""pendular.bridge"""
