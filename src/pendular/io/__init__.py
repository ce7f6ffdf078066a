"""pendular.io"""
