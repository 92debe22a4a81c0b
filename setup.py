"""Build the optional compiled CBF-QP kernel; everything else is configured in pyproject.toml.

The extension is optional: where no C compiler is available the install still succeeds and the
filter uses DAQP for every call (``verifiers.qp.kernel_available()`` says which).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "verifiers.qp._smallqp",
            sources=["verifiers/qp/_smallqp.c"],
            extra_compile_args=["-O2"],
            optional=True,
        )
    ]
)
