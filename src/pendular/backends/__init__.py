"""pendular.backends"""
