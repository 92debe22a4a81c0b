"""Build the optional compiled kernels; everything else is configured in pyproject.toml.

The extensions are optional: where no C compiler is available the install still succeeds, the
CBF-QP filter uses DAQP for every call (``verifiers.qp.kernel.kernel_available()`` says which),
the highway monitors their numpy paths and the shield's NaN test of a state numpy's dot product.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "verifiers.qp._smallqp",
            sources=["verifiers/qp/_smallqp.c"],
            extra_compile_args=["-O2"],
            optional=True,
        ),
        Extension(
            "shield.highway._rss_margins",
            sources=["shield/highway/_rss_margins.c"],
            extra_compile_args=["-O2"],
            optional=True,
        ),
        Extension(
            "shield.runtime._finite",
            sources=["shield/runtime/_finite.c"],
            extra_compile_args=["-O2"],
            optional=True,
        ),
    ]
)
