"""pendular.transport"""
