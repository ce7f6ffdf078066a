"""pendular.particles"""
