<!-- bumpmap and normalmap (textures from scripts/material_textures.py): a bump-mapped
     rough-plastic sphere, a strongly bump-mapped diffuse sphere without the shadowing
     term, a normal-mapped anisotropic rough-metal panel and a normal-mapped floor, under
     the sky map and a spot light. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 2.0, 6.0" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="0.6"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="2, 4, 3" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="40, 36, 30"/>
        <float name="cutoff_angle" value="35"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world"><scale value="6"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="normalmap">
            <texture name="normalmap" type="bitmap">
                <string name="filename" value="ripples.png"/>
                <boolean name="raw" value="true"/>
                <transform name="to_uv"><scale value="3"/></transform>
            </texture>
            <bsdf type="roughplastic">
                <float name="alpha" value="0.1"/>
                <rgb name="diffuse_reflectance" value="0.35, 0.3, 0.25"/>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-1.9" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="bumpmap">
            <texture type="bitmap">
                <string name="filename" value="bumps.exr"/>
                <transform name="to_uv"><scale x="2" y="1"/></transform>
            </texture>
            <float name="scale" value="0.15"/>
            <bsdf type="roughplastic">
                <float name="alpha" value="0.15"/>
                <rgb name="diffuse_reflectance" value="0.7, 0.2, 0.15"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.8" z="0"/>
        <float name="radius" value="0.8"/>
        <bsdf type="bumpmap">
            <texture type="bitmap">
                <string name="filename" value="bumps.exr"/>
            </texture>
            <float name="scale" value="0.3"/>
            <boolean name="use_shadowing_function" value="false"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.7"/></bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.8" y="0.8"/><rotate y="1" angle="-25"/><translate value="1.9, 0.9, 0"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="normalmap">
                <texture name="normalmap" type="bitmap">
                    <string name="filename" value="ripples.png"/>
                    <boolean name="raw" value="true"/>
                </texture>
                <bsdf type="roughconductor">
                    <float name="alpha_u" value="0.12"/>
                    <float name="alpha_v" value="0.35"/>
                    <string name="material" value="Cu"/>
                </bsdf>
            </bsdf>
        </bsdf>
    </shape>
</scene>
