"""pendular.network"""
